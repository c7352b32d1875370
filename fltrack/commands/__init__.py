"""The subcommands of ``fltrack`` (the parser and dispatch are fltrack/cli.py): one module per
command group (simulate: run, sweep, convergence, verify, linearize, maps; files: init,
build, pack, container, refs, systems, formation, docs, check, validate), common: what
they share."""
