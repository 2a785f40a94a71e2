"""An example sh-gym plug-in package: a lidar potential-field planner and a room scenario.

Installed (`pip install -e examples/plugin`), its entry points make both known to
`sh-gym` by name (`potential-field`, `Room`); without installing, the import paths
`shgym_example_plugin.potential_field:make_potential_field` and
`shgym_example_plugin.room:ROOM` work wherever the package is importable.
"""
