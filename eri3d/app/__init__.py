"""The application: the command line, the demo and its report. The only sub-package that
may import every other one; nothing imports it."""
