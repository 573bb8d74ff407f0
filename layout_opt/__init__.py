"""layout_opt: the outer search over lab layouts, and the command line."""
