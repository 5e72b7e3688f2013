from acorn.environment import apply_defaults

apply_defaults()
