"""The procedural generator of houses and episodes (``cpartnr tasks generate``).

:func:`~cpartnr.tasks.generator.split.generate_split` builds a whole split and
:func:`~cpartnr.tasks.generator.split.write_split` writes it; the catalogue holds the
room, furniture and object types, ``houses`` the layouts, ``draft`` and ``episodes`` the
tasks, ``goals`` their evaluation and ``language`` their instruction.
"""
