"""The facts about a Python that a georotor FMU needs to start it in a host without Python.

Run with ``python -I`` (isolated: no PYTHON* variables, no user site, the script's folder not
on sys.path) and an empty environment, by build_fmu.py for the build Python (its output goes
into resources/georotor_python.cfg) and by the FMU's loader (fmi2_loader.c) for the Python that
GEOROTOR_PYTHON names. Prints key=value lines; ``path`` repeats (sys.path in order).
"""

import os
import sys
import sysconfig

v = sysconfig.get_config_var
libdir = v("LIBDIR") or ""
candidates = [os.path.join(libdir, n) for n in (v("LDLIBRARY"), v("INSTSONAME")) if n]
# a shared libpython only (a static build, e.g. Debian's /usr/bin/python3, cannot be embedded)
lib = next((os.path.realpath(c) for c in candidates
            if ".so" in os.path.basename(c) and os.path.exists(c)), "")
print("version={}.{}.{}".format(*sys.version_info[:3]))
print("executable=" + sys.executable)
for key in ("prefix", "exec_prefix", "base_prefix", "base_exec_prefix"):
    print(key + "=" + getattr(sys, key))
print("libpython=" + lib)
for p in sys.path:
    if p:
        print("path=" + p)
