"""Studies: cases, ids and executors (:mod:`.cases`), the paper's study (:mod:`.paper`) and the
whole jobs behind ``granmix reproduce`` and ``granmix sweep`` (:mod:`.jobs`)."""
