# The paper's protocol above everything else: `experiment` (augment -> train -> detect -> AP
# tables, report.html) and the pilot rows of Table 1.
viewaug_module(viewaug_experiment viewaug_pipeline viewaug_manifest viewaug_detectors viewaug_eval
               viewaug_augment viewaug_datasets viewaug_core)
