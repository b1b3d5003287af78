"""The dist-tlc command and its subcommands (each also runs as a launch/ script)."""
