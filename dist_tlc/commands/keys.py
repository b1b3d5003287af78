"""Generate ZeroMQ CURVE keys for a learner bound to a non-loopback address.

  dist-tlc keys keys/                            # server + one shared client keypair, authorized_clients/
  dist-tlc keys keys/ --client node2 --client node3   # one keypair per actor host (keys/clients/NAME/)
Then set transport.keys_dir = "keys/" (or --set transport.keys_dir='"keys/"') on the learner and
copy keys/ (without server.key_secret) to the actor hosts, or, with per-host keys, copy
keys/clients/NAME/ to host NAME and point its transport.keys_dir there. Deleting
keys/authorized_clients/NAME.key revokes host NAME from the learner's next start (docs/cluster.md).
Secret key files are created 0600 from their first byte.
"""
from __future__ import annotations

import argparse
import sys


from dist_tlc.transport import generate_keys
from dist_tlc.transport.security import check_client_name, generate_client_keys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("directory")
    ap.add_argument("--client", action="append", default=[], metavar="NAME",
                    help="write a keypair for actor host NAME (repeatable); the server keypair is made if missing")
    ap.add_argument("--overwrite", action="store_true", help="replace existing keys")
    args = ap.parse_args(argv)
    try:
        for name in args.client:  # all names first: a bad one writes nothing
            check_client_name(name)
        if not args.client:
            paths = generate_keys(args.directory, overwrite=args.overwrite)
            print(f"wrote CURVE keys to {args.directory}: {paths}")
        for name in args.client:
            paths = generate_client_keys(args.directory, name, overwrite=args.overwrite)
            print(f"wrote the keys of host {name} to {paths.client_public.parent} (copy that folder to {name}; "
                  f"delete {paths.authorized_dir / (name + '.key')} to revoke it)")
    except FileExistsError as e:
        print(f"error: {e} (pass --overwrite to replace)", file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
