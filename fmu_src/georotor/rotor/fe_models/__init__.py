"""The bundled finite-element rotor models (package data), exported from ROSS by
models/fe/export_ross.py; see models/fe/README.md."""
