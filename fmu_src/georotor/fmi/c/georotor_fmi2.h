/*
 * georotor_fmi2.h: the FMI 2.0 layer's function table (one exported symbol,
 * georotor_fmi2_layer_v1), shared by the FMI 2.0 loader (fmi2_loader.c) and the FMI 2.0 entry
 * points of the layer (fmi2_python.c); the rest they share is in georotor_common.h.
 */
#ifndef GEOROTOR_FMI2_H
#define GEOROTOR_FMI2_H

#include "fmi2Functions.h"
#include "georotor_common.h"

#define GEOROTOR_FMI2_FUNCTIONS(X)                                                           \
    X(SetDebugLogging) X(Instantiate) X(FreeInstance) X(SetupExperiment)                     \
    X(EnterInitializationMode) X(ExitInitializationMode) X(Terminate) X(Reset) X(GetReal)   \
    X(GetInteger) X(GetBoolean) X(GetString) X(SetReal) X(SetInteger) X(SetBoolean)          \
    X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate) X(SerializedFMUstateSize)     \
    X(SerializeFMUstate) X(DeSerializeFMUstate) X(GetDirectionalDerivative)                  \
    X(SetRealInputDerivatives) X(GetRealOutputDerivatives) X(DoStep) X(CancelStep)           \
    X(GetStatus) X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus) X(GetStringStatus)

typedef struct {
    int abi;
#define GR_MEMBER(f) fmi2##f##TYPE *f;
    GEOROTOR_FMI2_FUNCTIONS(GR_MEMBER)
#undef GR_MEMBER
} GeorotorLayer;

typedef const GeorotorLayer *georotor_layer_entry(const GeorotorHostInfo *info);

#endif
