/* The FMI 2.0 and 3.0 types of hdd_servo.h against the standard's own headers.
 *
 * Compiled twice, as C++ so that typeid spells out every type: with -DSTANDARD the types come
 * from the standard's fmi2Functions.h and fmi3Functions.h, without it from hdd_servo.h alone. Each build prints one
 * line per definition (the mangled type, which names each parameter's type, sizes, alignments,
 * underlying types, enumerator values, member offsets, macro values); the two outputs must be
 * identical, which the xtask checks. */
#ifdef STANDARD
#include "fmi2Functions.h"
#include "fmi3Functions.h"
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

    /* fmi3PlatformTypes.h */
    std::printf("macro fmi3True %d fmi3False %d\n", fmi3True, fmi3False);
    std::printf("macro fmi3ClockActive %d fmi3ClockInactive %d\n", fmi3ClockActive,
                fmi3ClockInactive);
    OBJECT_TYPE(fmi3Instance);
    OBJECT_TYPE(fmi3InstanceEnvironment);
    OBJECT_TYPE(fmi3FMUState);
    OBJECT_TYPE(fmi3ValueReference);
    OBJECT_TYPE(fmi3Float32);
    OBJECT_TYPE(fmi3Float64);
    OBJECT_TYPE(fmi3Int8);
    OBJECT_TYPE(fmi3UInt8);
    OBJECT_TYPE(fmi3Int16);
    OBJECT_TYPE(fmi3UInt16);
    OBJECT_TYPE(fmi3Int32);
    OBJECT_TYPE(fmi3UInt32);
    OBJECT_TYPE(fmi3Int64);
    OBJECT_TYPE(fmi3UInt64);
    OBJECT_TYPE(fmi3Boolean);
    OBJECT_TYPE(fmi3Char);
    OBJECT_TYPE(fmi3String);
    OBJECT_TYPE(fmi3Byte);
    OBJECT_TYPE(fmi3Binary);
    OBJECT_TYPE(fmi3Clock);

    /* fmi3FunctionTypes.h: enums */
    ENUM_TYPE(fmi3Status);
    ENUMERATOR(fmi3OK);
    ENUMERATOR(fmi3Warning);
    ENUMERATOR(fmi3Discard);
    ENUMERATOR(fmi3Error);
    ENUMERATOR(fmi3Fatal);
    ENUM_TYPE(fmi3DependencyKind);
    ENUMERATOR(fmi3Independent);
    ENUMERATOR(fmi3Constant);
    ENUMERATOR(fmi3Fixed);
    ENUMERATOR(fmi3Tunable);
    ENUMERATOR(fmi3Discrete);
    ENUMERATOR(fmi3Dependent);
    ENUM_TYPE(fmi3IntervalQualifier);
    ENUMERATOR(fmi3IntervalNotYetKnown);
    ENUMERATOR(fmi3IntervalUnchanged);
    ENUMERATOR(fmi3IntervalChanged);

    /* callbacks */
    OBJECT_TYPE(fmi3LogMessageCallback);
    OBJECT_TYPE(fmi3ClockUpdateCallback);
    OBJECT_TYPE(fmi3IntermediateUpdateCallback);
    OBJECT_TYPE(fmi3LockPreemptionCallback);
    OBJECT_TYPE(fmi3UnlockPreemptionCallback);

    /* the function types, in fmi3FunctionTypes.h's order */
    FUNCTION_TYPE(fmi3GetVersionTYPE);
    FUNCTION_TYPE(fmi3SetDebugLoggingTYPE);
    FUNCTION_TYPE(fmi3InstantiateModelExchangeTYPE);
    FUNCTION_TYPE(fmi3InstantiateCoSimulationTYPE);
    FUNCTION_TYPE(fmi3InstantiateScheduledExecutionTYPE);
    FUNCTION_TYPE(fmi3FreeInstanceTYPE);
    FUNCTION_TYPE(fmi3EnterInitializationModeTYPE);
    FUNCTION_TYPE(fmi3ExitInitializationModeTYPE);
    FUNCTION_TYPE(fmi3EnterEventModeTYPE);
    FUNCTION_TYPE(fmi3TerminateTYPE);
    FUNCTION_TYPE(fmi3ResetTYPE);
    FUNCTION_TYPE(fmi3GetFloat32TYPE);
    FUNCTION_TYPE(fmi3GetFloat64TYPE);
    FUNCTION_TYPE(fmi3GetInt8TYPE);
    FUNCTION_TYPE(fmi3GetUInt8TYPE);
    FUNCTION_TYPE(fmi3GetInt16TYPE);
    FUNCTION_TYPE(fmi3GetUInt16TYPE);
    FUNCTION_TYPE(fmi3GetInt32TYPE);
    FUNCTION_TYPE(fmi3GetUInt32TYPE);
    FUNCTION_TYPE(fmi3GetInt64TYPE);
    FUNCTION_TYPE(fmi3GetUInt64TYPE);
    FUNCTION_TYPE(fmi3GetBooleanTYPE);
    FUNCTION_TYPE(fmi3GetStringTYPE);
    FUNCTION_TYPE(fmi3GetBinaryTYPE);
    FUNCTION_TYPE(fmi3GetClockTYPE);
    FUNCTION_TYPE(fmi3SetFloat32TYPE);
    FUNCTION_TYPE(fmi3SetFloat64TYPE);
    FUNCTION_TYPE(fmi3SetInt8TYPE);
    FUNCTION_TYPE(fmi3SetUInt8TYPE);
    FUNCTION_TYPE(fmi3SetInt16TYPE);
    FUNCTION_TYPE(fmi3SetUInt16TYPE);
    FUNCTION_TYPE(fmi3SetInt32TYPE);
    FUNCTION_TYPE(fmi3SetUInt32TYPE);
    FUNCTION_TYPE(fmi3SetInt64TYPE);
    FUNCTION_TYPE(fmi3SetUInt64TYPE);
    FUNCTION_TYPE(fmi3SetBooleanTYPE);
    FUNCTION_TYPE(fmi3SetStringTYPE);
    FUNCTION_TYPE(fmi3SetBinaryTYPE);
    FUNCTION_TYPE(fmi3SetClockTYPE);
    FUNCTION_TYPE(fmi3GetNumberOfVariableDependenciesTYPE);
    FUNCTION_TYPE(fmi3GetVariableDependenciesTYPE);
    FUNCTION_TYPE(fmi3GetFMUStateTYPE);
    FUNCTION_TYPE(fmi3SetFMUStateTYPE);
    FUNCTION_TYPE(fmi3FreeFMUStateTYPE);
    FUNCTION_TYPE(fmi3SerializedFMUStateSizeTYPE);
    FUNCTION_TYPE(fmi3SerializeFMUStateTYPE);
    FUNCTION_TYPE(fmi3DeserializeFMUStateTYPE);
    FUNCTION_TYPE(fmi3GetDirectionalDerivativeTYPE);
    FUNCTION_TYPE(fmi3GetAdjointDerivativeTYPE);
    FUNCTION_TYPE(fmi3EnterConfigurationModeTYPE);
    FUNCTION_TYPE(fmi3ExitConfigurationModeTYPE);
    FUNCTION_TYPE(fmi3GetIntervalDecimalTYPE);
    FUNCTION_TYPE(fmi3GetIntervalFractionTYPE);
    FUNCTION_TYPE(fmi3GetShiftDecimalTYPE);
    FUNCTION_TYPE(fmi3GetShiftFractionTYPE);
    FUNCTION_TYPE(fmi3SetIntervalDecimalTYPE);
    FUNCTION_TYPE(fmi3SetIntervalFractionTYPE);
    FUNCTION_TYPE(fmi3SetShiftDecimalTYPE);
    FUNCTION_TYPE(fmi3SetShiftFractionTYPE);
    FUNCTION_TYPE(fmi3EvaluateDiscreteStatesTYPE);
    FUNCTION_TYPE(fmi3UpdateDiscreteStatesTYPE);
    FUNCTION_TYPE(fmi3EnterContinuousTimeModeTYPE);
    FUNCTION_TYPE(fmi3CompletedIntegratorStepTYPE);
    FUNCTION_TYPE(fmi3SetTimeTYPE);
    FUNCTION_TYPE(fmi3SetContinuousStatesTYPE);
    FUNCTION_TYPE(fmi3GetContinuousStateDerivativesTYPE);
    FUNCTION_TYPE(fmi3GetEventIndicatorsTYPE);
    FUNCTION_TYPE(fmi3GetContinuousStatesTYPE);
    FUNCTION_TYPE(fmi3GetNominalsOfContinuousStatesTYPE);
    FUNCTION_TYPE(fmi3GetNumberOfEventIndicatorsTYPE);
    FUNCTION_TYPE(fmi3GetNumberOfContinuousStatesTYPE);
    FUNCTION_TYPE(fmi3EnterStepModeTYPE);
    FUNCTION_TYPE(fmi3GetOutputDerivativesTYPE);
    FUNCTION_TYPE(fmi3DoStepTYPE);
    FUNCTION_TYPE(fmi3ActivateModelPartitionTYPE);
    return 0;
}
