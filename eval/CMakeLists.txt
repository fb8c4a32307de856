# AP (VOC2007 11-point, VOC2010 area), PR curves, viewpoint subsets, experiment runner, report.
viewaug_module(viewaug_eval viewaug_core viewaug_datasets)
