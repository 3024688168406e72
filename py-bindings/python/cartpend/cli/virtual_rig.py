"""`cartpend virtual-rig`: the simulator behind the rig's wire protocol (the Rust `cartpend-rig`)."""

from cartpend.cli._forward import forwarding

NAME = "virtual-rig"
HELP = "serve the simulator behind the rig protocol in real time, with fault injection (see --help)"
DESCRIPTION = HELP
ADD_HELP = False

add_arguments, run, run_argv = forwarding("cartpend-rig", "virtual-rig")
