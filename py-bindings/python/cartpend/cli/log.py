"""`cartpend log`: read rig logs; `cartpend log export LOG --csv OUT` writes the sim-vs-real CSV,
`--mcap OUT.mcap` the file Foxglove opens."""

from cartpend.cli._forward import forwarding

NAME = "log"
HELP = "rig run logs: `export LOG --csv OUT` (t,u,x,theta,...) and/or `--mcap OUT.mcap` (Foxglove), `info LOG` (see --help)"
DESCRIPTION = HELP
ADD_HELP = False

add_arguments, run, run_argv = forwarding("cartpend-rig", "log", empty=("--help",))
