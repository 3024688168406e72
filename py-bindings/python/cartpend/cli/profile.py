"""`cartpend profile`: show, list and check rig profiles."""

from __future__ import annotations

import argparse

import cartpend

NAME = "profile"
HELP = "show, list or check rig profiles"
DESCRIPTION = "Work with rig profiles: built-in names (report-rig, report-identified) or TOML files."


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    show = sub.add_parser(
        "show",
        help="print a profile as complete TOML (every value, every effect)",
        description="Print a profile (built-in name or TOML file) as complete TOML that reads back unchanged.",
    )
    show.add_argument("name", metavar="NAME_OR_PATH", help="built-in profile name or path to a TOML file")
    show.add_argument("--effects-on", action="store_true", help="print only the names of the effects that are on")
    show.set_defaults(_action=_show)
    lst = sub.add_parser("list", help="list the built-in profiles", description="List the built-in profiles.")
    lst.set_defaults(_action=_list)
    check = sub.add_parser(
        "check",
        help="validate profile files as a rig deployment does; exit status 2 on the first error",
        description="Validate profile files (ranges, unknown keys, cross-field rules) and refuse what "
        "`cartpend deploy` refuses (a soft limit off the rail, no amplifier saturation).",
    )
    check.add_argument("paths", nargs="+", metavar="NAME_OR_PATH")
    check.set_defaults(_action=_check)


def run(args: argparse.Namespace) -> int:
    return args._action(args)


def _show(args: argparse.Namespace) -> int:
    p = cartpend.load_profile(args.name)
    if args.effects_on:
        print("\n".join(p.effects_on()))
    else:
        print(p.to_toml(), end="")
    return 0


def _list(args: argparse.Namespace) -> int:
    for name in cartpend.builtin_profiles():
        p = cartpend.Profile.builtin(name)
        print(f"{name:<20} {p.description}")
    return 0


def _check(args: argparse.Namespace) -> int:
    from cartpend import _core

    for path in args.paths:
        try:
            p = cartpend.load_profile(path)
        except (ValueError, TypeError) as e:
            raise type(e)(f"{path}: {e}") from None
        try:
            _core.check_rig_profile(p)  # the rig crate's own check: deploy's, not a copy of it
        except ValueError as e:
            raise ValueError(f"{path}: a valid profile, but a rig deployment refuses it: {e}") from None
        print(f"{path}: ok ({p.actuation}; on: {', '.join(p.effects_on())})")
    return 0
