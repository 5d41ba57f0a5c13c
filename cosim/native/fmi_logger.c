/*
 * The FMI 2.0 logger of every FMU instance the workbench creates.
 *
 * FMI 2.0's logger is variadic (printf-style), which ctypes cannot receive, so this function
 * formats the message and hands the finished text to one Python sink, registered once per
 * process. The instance is identified by the componentEnvironment the FMU passes back: each
 * instance gets its own id there, so every message reaches the instance that sent it, and no
 * callback of an instance that no longer exists is ever called.
 */
#include <stdarg.h>
#include <stdio.h>

typedef void (*cosim_log_sink)(void *environment, const char *instance, int status, const char *category,
                               const char *message);

static cosim_log_sink sink = NULL;

void cosim_set_log_sink(cosim_log_sink function) { sink = function; }

void cosim_fmi2_logger(void *environment, const char *instance, int status, const char *category, const char *message,
                       ...) {
    char text[4096];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "", args);
    va_end(args);
    if (sink) sink(environment, instance, status, category, text);
}
