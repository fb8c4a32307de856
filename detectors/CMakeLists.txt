# features/ (FHOG, pyramids), lda/ (whitening statistics, exemplars), dpm/ (model, train, detect).
viewaug_module(viewaug_detectors viewaug_core viewaug_datasets)
