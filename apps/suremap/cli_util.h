// Small helpers shared by the suremap commands: strict number parsing and the one-line error convention
// (exit 2 for bad usage or bad input, exit 1 for a failure while running).
#pragma once

#include <string>

#include "runtime/status.h"

namespace sure::app {

bool ParseInt(const std::string& s, long lo, long hi, int* out);
bool ParseDouble(const std::string& s, double lo, double hi, double* out);
int UsageError(const char* command, const std::string& message);  // prints "suremap CMD: message", returns 2
int Fail(const char* command, const Status& st);                  // prints the status, returns 1
int BadInput(const char* command, const Status& st);              // prints the status, returns 2
// The "command" member of a previous report.json ("" when unreadable).
std::string ReportCommand(const std::string& report_path);

}  // namespace sure::app
