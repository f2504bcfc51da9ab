"""``omni-team-key``: make and name the team keys of the radio link (never in the repository).

    omni-team-key generate --team cyan [--out PATH] [--force]   # 32 random bytes, mode 0600
    omni-team-key show-id  --team cyan [--key PATH]             # the key id, safe to show
    omni-team-key path     --team cyan                          # where the default key lives

The default place is ``$XDG_CONFIG_HOME/omni-soccer/keys/<team>.key`` (``~/.config`` when
XDG_CONFIG_HOME is unset), folder 0700, file 0600. Copy the same file to every host of the team
(``scp -p``, keeping the mode) and give its path to the team links as ``key_file``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from omni_runtime.names import TEAMS
from omni_runtime.process import EXIT_BAD_CONFIG
from team_link.core import KeyFileError, default_key_path, generate_key, key_id, load_key, write_key

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="omni-team-key", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="write a new random team key (mode 0600)")
    gen.add_argument("--team", required=True, choices=TEAMS)
    gen.add_argument("--out", type=Path, help="key file (default: the team's under "
                     "$XDG_CONFIG_HOME/omni-soccer/keys)")
    gen.add_argument("--force", action="store_true", help="replace an existing key file")
    show = sub.add_parser("show-id", help="print the key id (first 8 bytes of its SHA-256)")
    show.add_argument("--team", choices=TEAMS, default="cyan")
    show.add_argument("--key", type=Path, help="key file (default: the team's)")
    where = sub.add_parser("path", help="print the default key file of a team")
    where.add_argument("--team", required=True, choices=TEAMS)
    args = parser.parse_args(argv)

    try:
        if args.command == "generate":
            path = args.out or default_key_path(args.team)
            key = generate_key()
            write_key(path, key, force=args.force)
            print(f"wrote {path} (mode 0600), key id {key_id(key):016x}")
        elif args.command == "show-id":
            path = args.key or default_key_path(args.team)
            print(f"{key_id(load_key(path)):016x}  {path}")
        else:
            print(default_key_path(args.team))
    except KeyFileError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    return 0


if __name__ == "__main__":
    sys.exit(main())
