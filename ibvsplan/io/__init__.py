"""File and bag input/output.  Nothing outside this package (and the CLI) touches the file system."""
