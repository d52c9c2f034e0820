"""Figures: one run (:mod:`.run`) and the paper's Figures 2-5 from a study dataset
(:mod:`.paper`)."""
