"""``cop-balance secure KEYSTORE``: create or update a run's SROS2 keystore (runs/security.py)
and print the environment that secures a process in one of its enclaves (a user's driver, the
tools)."""


def cmd_secure(args) -> int:
    from cop_balance_tools.runs.security import enclave, endpoints, prepare, TOOLS
    env = prepare(args.keystore, args.namespace, args.governance)
    names = [enclave(n) for n in endpoints()]
    print(f'keystore {env["ROS_SECURITY_KEYSTORE"]}: {args.governance} governance, enclaves '
          f'{", ".join(names)} (domain and namespace of this shell)')
    for k, v in env.items():
        print(f'export {k}={v}')
    print(f'export ROS_SECURITY_ENCLAVE_OVERRIDE={enclave(args.enclave or TOOLS)}')
    return 0


def add_parser(sub) -> None:
    from cop_balance_tools.runs.security import GOVERNANCE
    s = sub.add_parser('secure', help='create or update the SROS2 keystore of secured runs')
    s.add_argument('keystore')
    s.add_argument('--namespace', default='/', help='the runs\' namespace')
    s.add_argument('--governance', choices=GOVERNANCE, default=GOVERNANCE[0],
                   help='authenticate (default: authentication and access control) or '
                        'encrypt (also encrypted)')
    s.add_argument('--enclave', default=None, metavar='NODE',
                   help='the node whose enclave the printed override names (default: the '
                        'tools\'; cop_balance_sim for a driver of the contract)')
    s.set_defaults(func=cmd_secure)
