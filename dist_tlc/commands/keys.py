"""Generate ZeroMQ CURVE keys for a learner bound to a non-loopback address.

  dist-tlc keys keys/            # server + one client keypair, authorized_clients/
Then set transport.keys_dir = "keys/" (or --set transport.keys_dir='"keys/"') on the learner and
copy keys/ (without server.key_secret) to the actor hosts.
"""
from __future__ import annotations

import argparse
import sys


from dist_tlc.transport import generate_keys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory")
    ap.add_argument("--overwrite", action="store_true", help="replace existing keys")
    args = ap.parse_args(argv)
    try:
        paths = generate_keys(args.directory, overwrite=args.overwrite)
    except FileExistsError as e:
        print(f"error: {e} (pass --overwrite to replace)", file=sys.stderr)
        return 2
    print(f"wrote CURVE keys to {args.directory}: {paths}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
