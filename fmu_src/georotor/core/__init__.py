"""The numerical core: plain numpy/scipy, the same in-process and inside every FMU.

Systems x' = A x + f(t) and rotors (:mod:`.systems`), forcing as linear exosystems
(:mod:`.forcing`), the exact sub-flows (:mod:`.flows`), methods as coefficient tables
(:mod:`.tableaus`) run by one engine (:mod:`.methods`), fixed-step runs (:mod:`.simulate`) on
one time-grid convention (:mod:`.grid`), the exact reference solution (:mod:`.exact`) and
backward error analysis (:mod:`.bea`).
"""
