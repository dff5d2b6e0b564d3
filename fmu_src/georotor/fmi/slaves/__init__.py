"""One module per FMU, each a thin :class:`georotor.fmi.Slave`: FMI variables to a core object.

build_fmu.py builds one FMU per module here whose name is a model name (CamelCase); an FMU
carries only its own slave module.
"""
