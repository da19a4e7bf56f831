# Which recipe each sample scan gets (globs match the path relative to this folder);
# `make demo` passes the cell on the command line, this one is the default.
gluekit: 1
cell: ../../recipes/cells/fanuc-m900ia.yaml
recipes:
  - {glob: "z-*", recipe: ../../recipes/z-stringer.yaml}
  - {glob: "l-*", recipe: ../../recipes/l-stringer.yaml}
  - {glob: "t-*", recipe: ../../recipes/t-stringer.yaml}
  - {glob: "j-*", recipe: ../../recipes/j-stringer.yaml}
  - {glob: "hat-*", recipe: ../../recipes/hat-stringer.yaml}
