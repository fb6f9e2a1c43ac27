"""The Python face of pneubend: what `import pneubend_cli` exports (see the package's `__init__`)."""
