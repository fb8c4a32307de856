// The options of every stage as the manifest sets them: each struct lives in its own module
// (core/options.h gives the convention); datasets_manifest/schema/manifest.schema.json documents
// the same fields and defaults, and a test keeps the two in step.
#pragma once

#include "augment/align/align_options.h"
#include "augment/pipeline/pipeline_options.h"
#include "augment/render/render_settings.h"
#include "augment/synth/synth_options.h"
#include "detectors/dpm/detector_options.h"
#include "eval/eval_options.h"
