# The scorer: AP (VOC2007 11-point, VOC2010 area), comp3 files, viewpoint subsets, PR plots, and
# the evaluation options. Sees core and the datasets layer only (no renderer, no detector).
viewaug_module(viewaug_eval viewaug_core viewaug_datasets)
