"""`cartpend log`: read rig logs; `cartpend log export LOG --csv OUT` writes the sim-vs-real CSV."""

from cartpend.cli._forward import forwarding

NAME = "log"
HELP = "rig run logs: `export LOG --csv OUT` (t,u,x,theta,...), `info LOG` (see --help)"
DESCRIPTION = HELP
ADD_HELP = False

add_arguments, run, run_argv = forwarding("cartpend-rig", "log", empty=("--help",))
