#include "apps/viewaug/commands/commands.h"

int main(int argc, char** argv) { return viewaug::cli::Main(argc, argv); }
