"""Components connected to a rotor's ports and shaft (bearings, drives, controllers): their numerics, in plain numpy; each component's FMU slave is in georotor.fmi.slaves."""
