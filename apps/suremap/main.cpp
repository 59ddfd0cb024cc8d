// suremap: the SURE-Map application. Subcommands register themselves (apps/command.h).
#include "apps/command.h"

int main(int argc, char** argv) {
  return sure::cli::dispatch("suremap", argc, argv);
}
