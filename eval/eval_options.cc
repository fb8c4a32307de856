#include "eval/eval_options.h"

#include <set>

namespace viewaug {

using namespace option_rules;

std::vector<OptionError> EvaluationOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  if (metrics.empty()) r.Fail("metrics", "must list at least one metric");
  for (size_t i = 0; i < metrics.size(); ++i) r.OneOf(Str("metrics/", i), metrics[i], {"voc07", "voc10"});
  if (test_sets.empty()) r.Fail("test_sets", "must list at least one image set");
  r.Within("min_overlap", min_overlap, 0, 1);
  r.Within("rare_elevation", rare_elevation, -90, 90, "degrees");
  return e;
}

std::vector<OptionError> ExperimentOptions::Errors() const {
  std::vector<OptionError> e;
  Rules r(&e);
  if (components.empty()) r.Fail("components", "must list at least one component count");
  for (size_t i = 0; i < components.size(); ++i) r.Within(Str("components/", i), components[i], 1, 64);
  if (rows.empty()) r.Fail("rows", "must list at least one training row");
  std::set<std::string> names;
  for (size_t i = 0; i < rows.size(); ++i) {
    if (rows[i].name.empty()) r.Fail(Str("rows/", i, "/name"), "must not be empty");
    if (!names.insert(rows[i].name).second)
      r.Fail(Str("rows/", i, "/name"), Str("\"", rows[i].name, "\" is used by an earlier row"));
    if (rows[i].train.empty()) r.Fail(Str("rows/", i, "/train"), "must list at least one image set");
  }
  return e;
}

}  // namespace viewaug
