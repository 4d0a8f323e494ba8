"""Who may command the robot: a secured graph with SROS2 (DDS-Security authentication, access
control and encryption), ``cop-balance run --secure KEYSTORE`` and the launch file's
``secure:=KEYSTORE``.

One enclave per node of a run - ``/cop_balance/sim``, ``/cop_balance/controller``,
``/cop_balance/trajectory``, ``/cop_balance/recorder``, ``/cop_balance/markers`` - and
``/cop_balance/tools`` for the run's own monitor and the command-line tools (``cop-balance
param``, the launch file's start gate): each with a permission policy generated from the topic
contract (:func:`policy`), so each may publish and subscribe exactly what it uses - the
controller alone publishes the effort commands, the sim alone the sensor streams, the
recorder only subscribes (and publishes its status) - plus the parameter services of its own
node(s); the tools enclave may call every node's parameter services and subscribe, and
publishes nothing a node takes. With ``ROS_SECURITY_STRATEGY=Enforce`` a participant without the
keystore's certificate, or with an enclave whose permissions do not allow a topic, cannot
exchange it: the rogue commander of the tests never matches the sim.

The keystore is created where it does not exist (sros2's own API: the CA, the governance
signed by it); each run (re)writes the governance for the run's ``ROS_DOMAIN_ID`` and its
protection (:data:`GOVERNANCE`) and every enclave's permissions for its domain and namespace
(the files name both), creating an enclave's key and certificate once. sros2 and a Fast DDS
built with security are needed (../shared/ros2-security; the PyPI wheels' Fast DDS has none).
"""

from pathlib import Path
import os
from typing import Dict, List
import xml.etree.ElementTree as ET

from cop_balance_msgs_py import (NODE_CONTROLLER, NODE_MARKERS, NODE_RECORDER, NODE_SIM,
                                 NODE_TRAJECTORY, NODE_WAIT_MATCHED, plant_streams,
                                 PLANT_DOUBLE_SUPPORT, PLANT_UPRIGHT, qualified, TOPIC_CLOCK,
                                 TOPIC_COMMANDS, TOPIC_CONTROLLER_STATE, TOPIC_COP_DESIRED,
                                 TOPIC_COP_MEASURED, TOPIC_DIAGNOSTICS, TOPIC_EXTERNAL_FORCE,
                                 TOPIC_JOINT_STATES, TOPIC_MARKERS, TOPIC_ROBOT_DESCRIPTION,
                                 TOPIC_TRUE_COP)

ENCLAVE_ROOT = '/cop_balance'
TOOLS = 'tools'
#: The names of the run's own monitor node and the markers node's hidden reader node (they
#: share an enclave with the tools, resp. the markers node).
NODE_MONITOR = 'cop_balance_run_monitor'
NODE_MARKERS_READERS = f'_{NODE_MARKERS}_readers'

#: rclpy's parameter services of every node (and the type description service).
PARAMETER_SERVICES = ('describe_parameters', 'get_parameter_types', 'get_parameters',
                      'list_parameters', 'set_parameters', 'set_parameters_atomically',
                      'get_type_description')

#: Governance: 'authenticate' (the default) - authentication and access control, nothing
#: encrypted or signed; 'encrypt' - sros2's default governance, data, metadata and discovery
#: encrypted (SIGN is broken in this Fast DDS for payloads not a multiple of 4 bytes). Who may
#: command the robot is decided by the first two: a 3 s lockstep run went at 0.56 x real time
#: authenticated against 0.61 x unsecured, at 0.16 x encrypted, where the recorder fell
#: behind and lost 2790 messages (docs/hardware.md has the interleaved figures).
GOVERNANCE = ('authenticate', 'encrypt')


def enclave(node: str) -> str:
    """The enclave of a run's node (or TOOLS)."""
    return f'{ENCLAVE_ROOT}/{node.replace("cop_balance_", "")}'


def _streams() -> List[str]:
    """Every sensor stream of either plant model (one policy serves both)."""
    topics = [TOPIC_JOINT_STATES]
    for plant in (PLANT_DOUBLE_SUPPORT, PLANT_UPRIGHT):
        topics += [t for t in plant_streams(plant).corner_topics if t not in topics]
    return topics


def endpoints() -> Dict[str, Dict[str, List[str]]]:
    """{enclave's node: {'publish': topics, 'subscribe': topics, 'nodes': node names}} of the
    contract's topics, as the nodes create them (tests/e2e/test_security.py holds it against
    the graph of an unsecured run). '*' is every topic."""
    streams = _streams()
    common = ['rosout', '/parameter_events']
    return {
        NODE_SIM: {'publish': streams + [TOPIC_CLOCK, TOPIC_TRUE_COP, TOPIC_DIAGNOSTICS,
                                         TOPIC_ROBOT_DESCRIPTION, TOPIC_EXTERNAL_FORCE] + common,
                   'subscribe': [TOPIC_COMMANDS, '/parameter_events'], 'nodes': [NODE_SIM]},
        NODE_CONTROLLER: {'publish': [TOPIC_COMMANDS, TOPIC_COP_MEASURED,
                                      TOPIC_CONTROLLER_STATE, TOPIC_DIAGNOSTICS] + common,
                          'subscribe': streams + [TOPIC_COP_DESIRED, TOPIC_ROBOT_DESCRIPTION,
                                                  TOPIC_CLOCK, '/parameter_events'],
                          'nodes': [NODE_CONTROLLER]},
        NODE_TRAJECTORY: {'publish': [TOPIC_COP_DESIRED] + common,
                          'subscribe': [TOPIC_CLOCK, '/parameter_events'],
                          'nodes': [NODE_TRAJECTORY]},
        NODE_RECORDER: {'publish': [TOPIC_DIAGNOSTICS] + common, 'subscribe': ['*'],
                        'nodes': [NODE_RECORDER]},
        NODE_MARKERS: {'publish': [TOPIC_MARKERS] + common,
                       'subscribe': streams + [TOPIC_COP_DESIRED, TOPIC_EXTERNAL_FORCE,
                                               TOPIC_ROBOT_DESCRIPTION, TOPIC_CLOCK,
                                               '/parameter_events'],
                       'nodes': [NODE_MARKERS, NODE_MARKERS_READERS]},
        TOOLS: {'publish': common, 'subscribe': ['*'],
                'nodes': [NODE_MONITOR, NODE_WAIT_MATCHED, 'cop_balance_param_client',
                          'cop_balance_check_driver'],
                'calls': ['*']},
    }


def _qualify(topic: str, namespace: str) -> str:
    if topic == '*':
        return '/*'
    if not topic.startswith('/') or topic == '/parameter_events':
        return topic                        # rosout: relative to the profile's namespace
    return qualified(topic, namespace)


def policy(namespace: str = '/') -> str:
    """The SROS2 policy of a run's enclaves in ``namespace`` (module docstring)."""
    root = ET.Element('policy', version='0.2.0')
    enclaves = ET.SubElement(root, 'enclaves')
    for node, e in endpoints().items():
        profiles = ET.SubElement(ET.SubElement(enclaves, 'enclave', path=enclave(node)),
                                 'profiles')
        for name in e['nodes']:
            prof = ET.SubElement(profiles, 'profile', ns=namespace, node=name)
            for kind in ('publish', 'subscribe'):
                topics = ET.SubElement(prof, 'topics', **{kind: 'ALLOW'})
                for t in e[kind]:
                    ET.SubElement(topics, 'topic').text = _qualify(t, namespace)
            services = ET.SubElement(prof, 'services', reply='ALLOW', request='ALLOW')
            for s in PARAMETER_SERVICES:
                ET.SubElement(services, 'service').text = f'~/{s}'
            if e.get('calls'):
                calls = ET.SubElement(prof, 'services', request='ALLOW')
                ET.SubElement(calls, 'service').text = '/*'
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, 'unicode') + '\n'


def _governance(keystore: Path, protection: str) -> None:
    """The keystore's governance for the domain in effect and ``protection``, signed with its
    permissions CA (sros2's signing)."""
    from sros2 import _utilities
    path = keystore / 'enclaves' / 'governance.xml'
    tree = ET.parse(path)
    domain = os.environ.get('ROS_DOMAIN_ID', '0')
    for el in tree.iter('id'):
        el.text = domain
    kind = 'ENCRYPT' if protection == 'encrypt' else 'NONE'
    for tag in ('discovery_protection_kind', 'liveliness_protection_kind',
                'metadata_protection_kind', 'data_protection_kind'):
        for el in tree.iter(tag):
            el.text = kind
    for el in tree.iter('rtps_protection_kind'):
        el.text = 'SIGN' if protection == 'encrypt' else 'NONE'
    tree.write(path, xml_declaration=True, encoding='UTF-8')
    _utilities.create_smime_signed_file(keystore / 'public' / 'permissions_ca.cert.pem',
                                        keystore / 'private' / 'permissions_ca.key.pem', path,
                                        keystore / 'enclaves' / 'governance.p7s')


def prepare(keystore, namespace: str = '/', protection: str = 'authenticate') -> Dict[str, str]:
    """Create or update the keystore for a secured run (module docstring); returns the
    environment the secured processes need (ROS 2's own variables)."""
    if protection not in GOVERNANCE:
        raise ValueError(f'protection must be one of {", ".join(GOVERNANCE)}, got '
                         f'{protection!r}')
    # sros2 finds its templates through the ament index: the venv it is installed in.
    import sys
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    try:
        from sros2 import keystore as ks
    except ImportError:
        raise RuntimeError('--secure needs sros2 and a Fast DDS built with security '
                           '(../shared/ros2-security/install.sh; docs/hardware.md)') from None
    keystore = Path(keystore).resolve()
    if not ks.is_valid_keystore(keystore):
        keystore.mkdir(parents=True, exist_ok=True)
        ks.create_keystore(keystore)
    _governance(keystore, protection)
    policy_file = keystore / f'cop_balance_policy{namespace.replace("/", "_")}.xml'
    policy_file.write_text(policy(namespace))
    existing = ks.get_enclaves(keystore)
    for node in endpoints():
        name = enclave(node)
        if name not in existing:
            ks.create_enclave(keystore, name)
        ks.create_permission(keystore, name, policy_file)
    return {'ROS_SECURITY_KEYSTORE': str(keystore), 'ROS_SECURITY_ENABLE': 'true',
            'ROS_SECURITY_STRATEGY': 'Enforce'}
