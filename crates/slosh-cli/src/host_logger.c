/* The FMI 2.0 logger of slosh's in-process FMU hosts (`slosh fmu bench`, the Rust host test).
 * fmi2CallbackLogger is C-variadic, which stable Rust cannot define; this adapter formats the
 * message with vsnprintf and hands the finished string to a plain (non-variadic) sink. */
#include <stdarg.h>
#include <stdio.h>

typedef void (*slosh_log_sink)(void *ctx, int status, const char *category, const char *message);

/* What the host passes as componentEnvironment. */
typedef struct {
    slosh_log_sink sink;
    void *ctx;
} slosh_log_env;

void slosh_host_logger(void *env, const char *instance_name, int status, const char *category,
                       const char *format, ...) {
    (void)instance_name;
    const slosh_log_env *e = (const slosh_log_env *)env;
    if (e == NULL || e->sink == NULL || format == NULL) {
        return;
    }
    char buffer[4096];
    va_list args;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    e->sink(e->ctx, status, category, buffer);
}
