"""Building georotor's FMUs and SSPs from the installed package (``georotor build-fmu``): the
FMUs (:mod:`.fmu`), the variants with ports (:mod:`.variants`), the systems (:mod:`.systems`)
and their SSP files (:mod:`.ssp`). Host side: never inside an FMU."""
