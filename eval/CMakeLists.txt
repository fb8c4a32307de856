# AP (VOC2007 11-point, VOC2010 area), PR curves, viewpoint subsets, the experiment runner, report.
viewaug_module(viewaug_eval viewaug_core viewaug_datasets viewaug_detectors viewaug_augment)
