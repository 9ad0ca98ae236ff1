"""The app's screens, one module each; ``registry`` finds them (see its docstring)."""
