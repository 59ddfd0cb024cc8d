// surew: weights tools (convert, info, diff, random). Subcommands register themselves (apps/command.h).
#include "apps/command.h"

int main(int argc, char** argv) {
  return sure::cli::dispatch("surew", argc, argv);
}
