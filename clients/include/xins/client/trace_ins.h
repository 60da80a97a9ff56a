// The engine's INS pipeline over a recorded trace: the trace's accelerometer (the
// uncalibrated stream when there is no other), gyroscope, magnetometer and rotation vector
// samples merged in time order (ties: accelerometer, gyroscope, magnetometer, rotation vector),
// then Finish(). Used by the survey import (step times) and xins-ins-eval.
#ifndef XINS_CLIENT_TRACE_INS_H_
#define XINS_CLIENT_TRACE_INS_H_

#include "xins/client/ilc_trace.h"
#include "xins/engine/ins/ins_pipeline.h"

namespace xins::client {

void RunInsOnTrace(const Trace& trace, engine::InsPipeline* ins);

}  // namespace xins::client

#endif  // XINS_CLIENT_TRACE_INS_H_
