/* The FMI 2.0 types of hdd_servo.h against the standard's own headers.
 *
 * Compiled twice, as C++ so that typeid spells out every type: with -DSTANDARD the types come
 * from the standard's fmi2Functions.h, without it from hdd_servo.h alone. Each build prints one
 * line per definition (the mangled type, which names each parameter's type, sizes, alignments,
 * underlying types, enumerator values, member offsets, macro values); the two outputs must be
 * identical, which the xtask checks. */
#ifdef STANDARD
#include "fmi2Functions.h"
#else
#include "hdd_servo.h"
#endif

#include <cstddef>
#include <cstdio>
#include <type_traits>
#include <typeinfo>

#define FUNCTION_TYPE(T) std::printf("function %s %s\n", #T, typeid(T).name())
#define OBJECT_TYPE(T)                                                                     \
    std::printf("type %s %s size %u align %u\n", #T, typeid(T).name(), (unsigned)sizeof(T), \
                (unsigned)alignof(T))
#define ENUM_TYPE(T)                                                                \
    OBJECT_TYPE(T);                                                                 \
    std::printf("enum %s underlying %s\n", #T, typeid(std::underlying_type<T>::type).name())
#define ENUMERATOR(E) std::printf("enumerator %s %d\n", #E, (int)(E))
#define MEMBER(S, M)                                                                 \
    std::printf("member %s.%s %s offset %u\n", #S, #M, typeid(((S *)0)->M).name(), \
                (unsigned)offsetof(S, M))

int main() {
    /* fmi2TypesPlatform.h */
    std::printf("macro fmi2TypesPlatform %s\n", fmi2TypesPlatform);
    std::printf("macro fmi2True %d fmi2False %d\n", fmi2True, fmi2False);
    OBJECT_TYPE(fmi2Component);
    OBJECT_TYPE(fmi2ComponentEnvironment);
    OBJECT_TYPE(fmi2FMUstate);
    OBJECT_TYPE(fmi2ValueReference);
    OBJECT_TYPE(fmi2Real);
    OBJECT_TYPE(fmi2Integer);
    OBJECT_TYPE(fmi2Boolean);
    OBJECT_TYPE(fmi2Char);
    OBJECT_TYPE(fmi2String);
    OBJECT_TYPE(fmi2Byte);

    /* fmi2FunctionTypes.h: enums */
    ENUM_TYPE(fmi2Status);
    ENUMERATOR(fmi2OK);
    ENUMERATOR(fmi2Warning);
    ENUMERATOR(fmi2Discard);
    ENUMERATOR(fmi2Error);
    ENUMERATOR(fmi2Fatal);
    ENUMERATOR(fmi2Pending);
    ENUM_TYPE(fmi2Type);
    ENUMERATOR(fmi2ModelExchange);
    ENUMERATOR(fmi2CoSimulation);
    ENUM_TYPE(fmi2StatusKind);
    ENUMERATOR(fmi2DoStepStatus);
    ENUMERATOR(fmi2PendingStatus);
    ENUMERATOR(fmi2LastSuccessfulTime);
    ENUMERATOR(fmi2Terminated);

    /* callbacks and structs */
    OBJECT_TYPE(fmi2CallbackLogger);
    OBJECT_TYPE(fmi2CallbackAllocateMemory);
    OBJECT_TYPE(fmi2CallbackFreeMemory);
    OBJECT_TYPE(fmi2StepFinished);
    OBJECT_TYPE(fmi2CallbackFunctions);
    MEMBER(fmi2CallbackFunctions, logger);
    MEMBER(fmi2CallbackFunctions, allocateMemory);
    MEMBER(fmi2CallbackFunctions, freeMemory);
    MEMBER(fmi2CallbackFunctions, stepFinished);
    MEMBER(fmi2CallbackFunctions, componentEnvironment);
    OBJECT_TYPE(fmi2EventInfo);
    MEMBER(fmi2EventInfo, newDiscreteStatesNeeded);
    MEMBER(fmi2EventInfo, terminateSimulation);
    MEMBER(fmi2EventInfo, nominalsOfContinuousStatesChanged);
    MEMBER(fmi2EventInfo, valuesOfContinuousStatesChanged);
    MEMBER(fmi2EventInfo, nextEventTimeDefined);
    MEMBER(fmi2EventInfo, nextEventTime);

    /* the function types, common and co-simulation */
    FUNCTION_TYPE(fmi2GetTypesPlatformTYPE);
    FUNCTION_TYPE(fmi2GetVersionTYPE);
    FUNCTION_TYPE(fmi2SetDebugLoggingTYPE);
    FUNCTION_TYPE(fmi2InstantiateTYPE);
    FUNCTION_TYPE(fmi2FreeInstanceTYPE);
    FUNCTION_TYPE(fmi2SetupExperimentTYPE);
    FUNCTION_TYPE(fmi2EnterInitializationModeTYPE);
    FUNCTION_TYPE(fmi2ExitInitializationModeTYPE);
    FUNCTION_TYPE(fmi2TerminateTYPE);
    FUNCTION_TYPE(fmi2ResetTYPE);
    FUNCTION_TYPE(fmi2GetRealTYPE);
    FUNCTION_TYPE(fmi2GetIntegerTYPE);
    FUNCTION_TYPE(fmi2GetBooleanTYPE);
    FUNCTION_TYPE(fmi2GetStringTYPE);
    FUNCTION_TYPE(fmi2SetRealTYPE);
    FUNCTION_TYPE(fmi2SetIntegerTYPE);
    FUNCTION_TYPE(fmi2SetBooleanTYPE);
    FUNCTION_TYPE(fmi2SetStringTYPE);
    FUNCTION_TYPE(fmi2GetFMUstateTYPE);
    FUNCTION_TYPE(fmi2SetFMUstateTYPE);
    FUNCTION_TYPE(fmi2FreeFMUstateTYPE);
    FUNCTION_TYPE(fmi2SerializedFMUstateSizeTYPE);
    FUNCTION_TYPE(fmi2SerializeFMUstateTYPE);
    FUNCTION_TYPE(fmi2DeSerializeFMUstateTYPE);
    FUNCTION_TYPE(fmi2GetDirectionalDerivativeTYPE);
    FUNCTION_TYPE(fmi2SetRealInputDerivativesTYPE);
    FUNCTION_TYPE(fmi2GetRealOutputDerivativesTYPE);
    FUNCTION_TYPE(fmi2DoStepTYPE);
    FUNCTION_TYPE(fmi2CancelStepTYPE);
    FUNCTION_TYPE(fmi2GetStatusTYPE);
    FUNCTION_TYPE(fmi2GetRealStatusTYPE);
    FUNCTION_TYPE(fmi2GetIntegerStatusTYPE);
    FUNCTION_TYPE(fmi2GetBooleanStatusTYPE);
    FUNCTION_TYPE(fmi2GetStringStatusTYPE);

    /* the function types, model exchange */
    FUNCTION_TYPE(fmi2EnterEventModeTYPE);
    FUNCTION_TYPE(fmi2NewDiscreteStatesTYPE);
    FUNCTION_TYPE(fmi2EnterContinuousTimeModeTYPE);
    FUNCTION_TYPE(fmi2CompletedIntegratorStepTYPE);
    FUNCTION_TYPE(fmi2SetTimeTYPE);
    FUNCTION_TYPE(fmi2SetContinuousStatesTYPE);
    FUNCTION_TYPE(fmi2GetDerivativesTYPE);
    FUNCTION_TYPE(fmi2GetEventIndicatorsTYPE);
    FUNCTION_TYPE(fmi2GetContinuousStatesTYPE);
    FUNCTION_TYPE(fmi2GetNominalsOfContinuousStatesTYPE);
    return 0;
}
