"""The names a model-exchange run's solver options choose from, in a module of their own
with no import: the command line's parser offers them without loading numpy or the solvers
(fltrack.master.jacobian uses them)."""

#: how the coupled ME master gets the Jacobian for an implicit solver (fltrack.master.jacobian):
#: "fmu" (the chain rule, each component's exact directional derivatives where it provides
#: them, its own differences where not), "component-fd" (the chain rule with every component
#: by its own differences), "fd" (scipy's finite differences of the whole coupled right-hand
#: side); "auto" is "fmu" for the implicit methods and nothing for the explicit ones
JACOBIANS = ("auto", "fmu", "component-fd", "fd")
