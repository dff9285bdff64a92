"""The ``fdsc`` command line (:mod:`fdsc.cli`), on top of the applications, the exporter and the master."""
