"""Files: NetCDF datasets (:mod:`.netcdf`), the atomic writer behind every file (:mod:`.atomic`)
and the user's input files (:mod:`.config`)."""
