"""``cop-balance``: bring-up, reports, bag tools, tuning and gain design for cop_balance.

  cop-balance run [--bag DIR] [--out DIR] [--duration S] [--params-file FILE]... [--gui]
                  [--robot URDF] [--namespace NS] [--no-sim] [--no-record] [--no-markers]
  cop-balance report BAG [-o DIR] [--robot URDF]
  cop-balance gains [--robot URDF] [--plant NAME] [--pole P | --bandwidth HZ | --q Q Q Q --r R |
                    --gains KP KD KF]
  cop-balance robot urdf DIMS.yaml -o ROBOT.urdf; cop-balance robot check ROBOT.urdf
  cop-balance param list|get|set|dump|load NODE ...
  cop-balance info|plot|play|replay-check BAG ...; cop-balance bag recover BAG
  cop-balance check-driver [...]
  cop-balance compare -o DIR [--laws ...] [--scenarios ...] [--duration S]
  cop-balance study SPEC.yaml -o DIR [--workers N] [--scheduler ADDRESS]
  cop-balance animate BAG -o FILE.gif [--fps 30] [--speed 1.0]
  cop-balance secure KEYSTORE [--namespace NS] [--governance authenticate|encrypt]
"""

import argparse
import os
import sys

from rclpy.executors import ExternalShutdownException

from cop_balance_tools.robot_tools import param_client
from cop_balance_tools.bags.bag import BagError
from cop_balance_tools.commands import (animate, bags, compare, driver, gains, robots, run,
                                        secure, study)
from cop_balance_tools.runs.launcher import ros_environment
from cop_balance_tools.robot_tools.param_client import ParamError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='cop-balance', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', required=True)
    for group in (run, gains, param_client, bags, driver, robots, compare, study, animate,
                  secure):
        group.add_parser(sub)
    return parser


def _main(argv) -> int:
    args = build_parser().parse_args(argv)
    # This process's own participants (the run monitor, play's publishers) take the same
    # middleware settings as the nodes it starts (Fast DDS reads them at their creation).
    os.environ.update(ros_environment())
    if getattr(args, 'duration', 1.0) <= 0:
        print('error: --duration must be > 0', file=sys.stderr)
        return 2
    return args.func(args)


def main(argv=None) -> int:
    try:
        return _main(argv)
    except (FileExistsError, FileNotFoundError, RuntimeError, TimeoutError, ValueError,
            ParamError, BagError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:          # also while the parser and the environment are built
        print('interrupted', file=sys.stderr)
        return 130
    except ExternalShutdownException:
        # SIGTERM: rclpy's handler shut the context down (the nodes were stopped on the way
        # out, the recorder last, so the bag is complete).
        print('terminated', file=sys.stderr)
        return 143


if __name__ == '__main__':
    sys.exit(main())
