/*
 * The C floor of the step-cost table: the paper case's closed loop with nothing around it.
 *
 * It dlopens the two FMU libraries the master runs (WaveExosystem and AuvLinear, extracted from
 * the same built .fmu files), instantiates and initialises them as the master does, and then per
 * point makes the master's FMI calls (fmi2GetReal of the waves' 6 outputs and of the plant's 4,
 * fmi2SetReal of the plant's 5 inputs, fmi2DoStep of each) straight through the functions it
 * looked up, computes the controller u = M_c [x; xi_hat] and the observer
 * xi_hat+ = M_o [xi_hat; F] with the project's linear blocks (linear_block.h, so the same bits),
 * and records the row [t, xi_hat, F, xi, w, q, theta, z, delta_s] -- the master's 14 columns in
 * its order -- into a block of 4096 rows that it reuses. No divergence check, no progress record,
 * no plan: what a compiled loop cannot go below. benchmarks/c_floor.py builds it at benchmark
 * time and writes its configuration.
 *
 * Usage: c_floor CONFIG STEPS [ROWS.bin]
 * Prints the seconds the loop took (after initialisation, before termination) and theta at t_N;
 * with ROWS.bin (STEPS < 4096: one block), writes every row there as float64.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "linear_block.h"

enum { ROWS = 4096, COLUMNS = 14, WAVES_OUT = 6, PLANT_OUT = 4, PLANT_IN = 5, STARTS = 64 };
/* Where each signal is in the vector (and a row): the master's column order. */
enum { T = 0, XI_HAT = 1, F = 3, XI = 7, X = 9, U = 13 };

typedef struct {
    fmi2Component instance;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} Fmu;

static void logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)environment;
    if (status == fmi2OK) return;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "%s [%s]: ", instance, category);
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

static void die(const char *what, const char *detail) {
    fprintf(stderr, "c_floor: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    exit(1);
}

static void *symbol(void *library, const char *name) {
    void *found = dlsym(library, name);
    if (!found) die("missing symbol", name);
    return found;
}

static void expect(FILE *config, const char *word) {
    char found[64];
    if (fscanf(config, "%63s", found) != 1 || strcmp(found, word) != 0) die("configuration: expected", word);
}

static void read_doubles(FILE *config, const char *word, int n, double *values) {
    expect(config, word);
    for (int i = 0; i < n; i++)
        if (fscanf(config, "%lf", &values[i]) != 1) die("configuration: too few numbers after", word);
}

static void read_vrs(FILE *config, const char *word, int n, fmi2ValueReference *vrs) {
    expect(config, word);
    for (int i = 0; i < n; i++)
        if (fscanf(config, "%u", &vrs[i]) != 1) die("configuration: too few value references after", word);
}

/* "fmu NAME LIBRARY GUID RESOURCES STOP COUNT (r|i VR VALUE)*": open, instantiate, set up with
 * start 0 and the stop time, set the start values, initialise. */
static Fmu open_fmu(FILE *config, const fmi2CallbackFunctions *callbacks) {
    char name[64], path[4096], guid[256], resources[4096];
    double stop;
    int count;
    expect(config, "fmu");
    if (fscanf(config, "%63s %4095s %255s %4095s %lf %d", name, path, guid, resources, &stop, &count) != 6)
        die("configuration: an fmu line is incomplete", NULL);
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) die("dlopen failed", dlerror());
    Fmu fmu;
    fmu.get_real = (fmi2GetRealTYPE *)symbol(library, "fmi2GetReal");
    fmu.set_real = (fmi2SetRealTYPE *)symbol(library, "fmi2SetReal");
    fmu.do_step = (fmi2DoStepTYPE *)symbol(library, "fmi2DoStep");
    fmu.terminate = (fmi2TerminateTYPE *)symbol(library, "fmi2Terminate");
    fmu.free_instance = (fmi2FreeInstanceTYPE *)symbol(library, "fmi2FreeInstance");
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)symbol(library, "fmi2Instantiate");
    fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)symbol(library, "fmi2SetInteger");
    fmu.instance = instantiate(name, fmi2CoSimulation, guid, resources, callbacks, fmi2False, fmi2False);
    if (!fmu.instance) die("fmi2Instantiate failed", name);
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)symbol(library, "fmi2SetupExperiment");
    if (setup(fmu.instance, fmi2False, 0.0, 0.0, fmi2True, stop) > fmi2Warning) die("fmi2SetupExperiment failed", name);
    for (int i = 0; i < count; i++) {
        char type[8];
        fmi2ValueReference vr;
        double value;
        if (fscanf(config, "%7s %u %lf", type, &vr, &value) != 3) die("configuration: a start value is incomplete", name);
        int status;
        if (type[0] == 'r') {
            status = fmu.set_real(fmu.instance, &vr, 1, &value);
        } else {
            fmi2Integer integer = (fmi2Integer)value;
            status = set_integer(fmu.instance, &vr, 1, &integer);
        }
        if (status > fmi2Warning) die("setting a start value failed", name);
    }
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)symbol(library, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = (fmi2ExitInitializationModeTYPE *)symbol(library, "fmi2ExitInitializationMode");
    if (enter(fmu.instance) > fmi2Warning || leave(fmu.instance) > fmi2Warning) die("initialisation failed", name);
    return fmu;
}

int main(int argc, char **argv) {
    if (argc < 3) die("usage: c_floor CONFIG STEPS [ROWS.bin]", NULL);
    FILE *config = fopen(argv[1], "r");
    if (!config) die("cannot open", argv[1]);
    long long n = atoll(argv[2]);
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    double h, controller[6], observer[12], vector[COLUMNS] = {0};
    fmi2ValueReference waves_out[WAVES_OUT], plant_out[PLANT_OUT], plant_in[PLANT_IN];
    read_doubles(config, "step", 1, &h);
    read_doubles(config, "controller", 6, controller);
    read_doubles(config, "observer", 12, observer);
    read_doubles(config, "xi_hat0", 2, vector + XI_HAT);
    read_vrs(config, "waves_out", WAVES_OUT, waves_out);
    read_vrs(config, "plant_out", PLANT_OUT, plant_out);
    read_vrs(config, "plant_in", PLANT_IN, plant_in);
    Fmu waves = open_fmu(config, &callbacks);
    Fmu plant = open_fmu(config, &callbacks);
    fclose(config);

    double *block = malloc(sizeof(double) * ROWS * COLUMNS);
    if (!block) die("out of memory", NULL);
    double feedback[6], stacked[6], inputs[PLANT_IN];
    long long row = 0;
    struct timespec began, ended;
    clock_gettime(CLOCK_MONOTONIC, &began);
    for (long long k = 0; k <= n; k++) {
        double t = (double)k * h;
        if (waves.get_real(waves.instance, waves_out, WAVES_OUT, vector + F) > fmi2Warning ||
            plant.get_real(plant.instance, plant_out, PLANT_OUT, vector + X) > fmi2Warning)
            die("fmi2GetReal failed", NULL);
        /* u = M_c [w, q, theta, z, xi_hat] */
        memcpy(feedback, vector + X, sizeof(double) * 4);
        memcpy(feedback + 4, vector + XI_HAT, sizeof(double) * 2);
        cosim_matvec(controller, 1, 6, feedback, vector + U);
        double *recorded = block + (row % ROWS) * COLUMNS;
        memcpy(recorded, vector, sizeof vector);
        recorded[T] = t;
        row++;
        if (k == n) break;
        double h_k = (double)(k + 1) * h - t; /* as the master: the step to the next grid point */
        /* xi_hat+ = M_o [xi_hat; F]; the plant takes [delta_s, F] */
        memcpy(stacked, vector + XI_HAT, sizeof(double) * 6);
        cosim_matvec(observer, 2, 6, stacked, vector + XI_HAT);
        inputs[0] = vector[U];
        memcpy(inputs + 1, vector + F, sizeof(double) * 4);
        if (plant.set_real(plant.instance, plant_in, PLANT_IN, inputs) > fmi2Warning ||
            waves.do_step(waves.instance, t, h_k, fmi2True) > fmi2Warning ||
            plant.do_step(plant.instance, t, h_k, fmi2True) > fmi2Warning)
            die("fmi2SetReal or fmi2DoStep failed", NULL);
    }
    clock_gettime(CLOCK_MONOTONIC, &ended);
    double seconds = (double)(ended.tv_sec - began.tv_sec) + 1e-9 * (double)(ended.tv_nsec - began.tv_nsec);
    long long kept = row < ROWS ? row : ROWS;
    double sum = 0.0; /* the rows are read, so no store into them can be left out */
    for (long long i = 0; i < kept * COLUMNS; i++) sum += block[i];
    printf("%.17g %.17g %.17g\n", seconds, vector[X + 2], sum);
    if (argc > 3) {
        if (row > ROWS) die("ROWS.bin: the rows of more than one block are not kept", argv[3]);
        FILE *out = fopen(argv[3], "wb");
        if (!out || fwrite(block, sizeof(double) * COLUMNS, (size_t)kept, out) != (size_t)kept || fclose(out) != 0)
            die("cannot write", argv[3]);
    }
    waves.terminate(waves.instance);
    plant.terminate(plant.instance);
    waves.free_instance(waves.instance);
    plant.free_instance(plant.instance);
    free(block);
    return 0;
}
