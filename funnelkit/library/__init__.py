"""The library file: its data objects (:mod:`~funnelkit.library.types`), how it is
read and written (:mod:`~funnelkit.library.io`), its schema and fields, the check
of a loaded library, its summary, the shipped files and the output-path guard."""
