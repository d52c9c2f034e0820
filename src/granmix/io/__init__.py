"""Files: run and study datasets (:mod:`.netcdf`) and the user's input files (:mod:`.config`)."""
