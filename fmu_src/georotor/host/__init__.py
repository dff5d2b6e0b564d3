"""Host-side tools, never bundled into an FMU: they drive FMUs through fmpy.

FMU log routing (:mod:`.fmulog`), an FMU instance wrapper and FMI value conversion
(:mod:`.fmu`), the co-simulation master (:mod:`.cosim`), the paper's rig as a system
(:mod:`.rig`), a progress display (:mod:`.progress`) and the cross-check reference files
(:mod:`.crosscheck`)."""
