"""The rotor models behind the FMUs, on the core: the Jeffcott rotor and the stepping object
every rotor FMU uses (:mod:`.model`), finite-element rotor data (:mod:`.fedata`, the bundled
models are package data in ``fe_models/``) and the FE model (:mod:`.fe`, :mod:`.sparse`), and the
sources a system simulator feeds a rotor with (:mod:`.sources`)."""
