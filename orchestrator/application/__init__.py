"""The application layer: a scenario or system turned into a run (:mod:`.assemble`), run
(:mod:`.api`, :mod:`.batch`), and drawn (:mod:`.plots`); the scenarios, the couplings, the
project's own SSP files (:mod:`.systems`) and the thrust-stand log a scenario replays."""
