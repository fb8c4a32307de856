#include "apps/viewaug/commands/commands.h"
#include "core/parallel.h"

int main(int argc, char** argv) {
  viewaug::RetainFreedMemory();  // before any work: see core/parallel.h
  return viewaug::cli::Main(argc, argv);
}
