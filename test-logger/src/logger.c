/* A logger callback with the exact FMI 2.0 signature (fmi2CallbackLogger is variadic). Like the
 * loggers of C masters (FMI Library, fmpy's logger proxy), it treats `message` as a printf format
 * and formats it with the variadic arguments, then hands the raw format and the result to Rust. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

extern void fmi_test_logger_sink(void *env, const char *instanceName, unsigned int status,
                                 const char *category, const char *format, const char *message);

void fmi_test_logger(void *env, const char *instanceName, unsigned int status,
                     const char *category, const char *message, ...) {
    va_list args;
    va_start(args, message);
    int n = vsnprintf(NULL, 0, message, args);
    va_end(args);
    if (n < 0) {
        fmi_test_logger_sink(env, instanceName, status, category, message, "<vsnprintf failed>");
        return;
    }
    char *buf = (char *)malloc((size_t)n + 1);
    if (!buf) return;
    va_start(args, message);
    vsnprintf(buf, (size_t)n + 1, message, args);
    va_end(args);
    fmi_test_logger_sink(env, instanceName, status, category, message, buf);
    free(buf);
}
