/* The generated header against the FMI 2.0 standard's own headers.
 *
 * fmi2Functions.h declares every function with the standard's types; hdd_servo.h, included
 * after it, declares them again as cbindgen generated them from the Rust exports, so any
 * difference is a "conflicting types" error. Linking against the FMU's binary makes a missing
 * export a link error.
 *
 * Compiled once more with -DONLY_GENERATED_HEADER, the declarations can come from hdd_servo.h
 * alone: taking each function's address through the standard's fmi2XxxTYPE then makes a
 * function missing from the header an (implicit declaration) error too. */
#ifndef ONLY_GENERATED_HEADER
#include "fmi2Functions.h"
#else
#define fmi2Version "2.0"
#endif
#include "hdd_servo.h"

#include <stdio.h>
#include <string.h>

static const struct {
    fmi2GetTypesPlatformTYPE *getTypesPlatform;
    fmi2GetVersionTYPE *getVersion;
    fmi2SetDebugLoggingTYPE *setDebugLogging;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *getReal;
    fmi2GetIntegerTYPE *getInteger;
    fmi2GetBooleanTYPE *getBoolean;
    fmi2GetStringTYPE *getString;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2SetStringTYPE *setString;
    fmi2GetFMUstateTYPE *getFMUstate;
    fmi2SetFMUstateTYPE *setFMUstate;
    fmi2FreeFMUstateTYPE *freeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *serializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *serializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *deSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *getDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *setRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *getRealOutputDerivatives;
    fmi2DoStepTYPE *doStep;
    fmi2CancelStepTYPE *cancelStep;
    fmi2GetStatusTYPE *getStatus;
    fmi2GetRealStatusTYPE *getRealStatus;
    fmi2GetIntegerStatusTYPE *getIntegerStatus;
    fmi2GetBooleanStatusTYPE *getBooleanStatus;
    fmi2GetStringStatusTYPE *getStringStatus;
    fmi2EnterEventModeTYPE *enterEventMode;
    fmi2NewDiscreteStatesTYPE *newDiscreteStates;
    fmi2EnterContinuousTimeModeTYPE *enterContinuousTimeMode;
    fmi2CompletedIntegratorStepTYPE *completedIntegratorStep;
    fmi2SetTimeTYPE *setTime;
    fmi2SetContinuousStatesTYPE *setContinuousStates;
    fmi2GetDerivativesTYPE *getDerivatives;
    fmi2GetEventIndicatorsTYPE *getEventIndicators;
    fmi2GetContinuousStatesTYPE *getContinuousStates;
    fmi2GetNominalsOfContinuousStatesTYPE *getNominalsOfContinuousStates;
} exported = {
    fmi2GetTypesPlatform,
    fmi2GetVersion,
    fmi2SetDebugLogging,
    fmi2Instantiate,
    fmi2FreeInstance,
    fmi2SetupExperiment,
    fmi2EnterInitializationMode,
    fmi2ExitInitializationMode,
    fmi2Terminate,
    fmi2Reset,
    fmi2GetReal,
    fmi2GetInteger,
    fmi2GetBoolean,
    fmi2GetString,
    fmi2SetReal,
    fmi2SetInteger,
    fmi2SetBoolean,
    fmi2SetString,
    fmi2GetFMUstate,
    fmi2SetFMUstate,
    fmi2FreeFMUstate,
    fmi2SerializedFMUstateSize,
    fmi2SerializeFMUstate,
    fmi2DeSerializeFMUstate,
    fmi2GetDirectionalDerivative,
    fmi2SetRealInputDerivatives,
    fmi2GetRealOutputDerivatives,
    fmi2DoStep,
    fmi2CancelStep,
    fmi2GetStatus,
    fmi2GetRealStatus,
    fmi2GetIntegerStatus,
    fmi2GetBooleanStatus,
    fmi2GetStringStatus,
    fmi2EnterEventMode,
    fmi2NewDiscreteStates,
    fmi2EnterContinuousTimeMode,
    fmi2CompletedIntegratorStep,
    fmi2SetTime,
    fmi2SetContinuousStates,
    fmi2GetDerivatives,
    fmi2GetEventIndicators,
    fmi2GetContinuousStates,
    fmi2GetNominalsOfContinuousStates,
};

int main(void) {
    const char *version = exported.getVersion();
    const char *platform = exported.getTypesPlatform();
    if (strcmp(version, fmi2Version) != 0 || strcmp(platform, fmi2TypesPlatform) != 0) {
        fprintf(stderr, "check_prototypes: version \"%s\", types platform \"%s\"; expected \"%s\", \"%s\"\n",
                version, platform, fmi2Version, fmi2TypesPlatform);
        return 1;
    }
    printf("check_prototypes: %u functions match the standard's prototypes (FMI %s, %s)\n",
           (unsigned)(sizeof exported / sizeof exported.doStep), version, platform);
    return 0;
}
