// dias's layout in Foxglove Studio 1.48's own format (docs/foxglove-layout.json is the same
// arrangement in the current Foxglove's format): a 3D view from above, the WRMSE, the log.
const DIAS_LAYOUT = {
  id: "dias",
  name: "dias",
  permission: "CREATOR_WRITE",
  baseline: {
    savedAt: undefined,
    data: {
      configById: {
        "3D!dias": {
          cameraState: { distance: 13, perspective: false, phi: 0, thetaOffset: 0,
                         targetOffset: [5, 5, 0], target: [0, 0, 0], targetOrientation: [0, 0, 0, 1],
                         fovy: 45, near: 0.5, far: 5000 },
          followMode: "follow-none", followTf: "map", scene: {}, transforms: {}, layers: {},
          topics: {
            "/scene": { visible: true },
            "/poses": { visible: true, type: "arrow" },
            "/estimate": { visible: true, colorMode: "colormap", colorMap: "turbo",
                           colorField: "value", minValue: 0, maxValue: 0.2 },
            "/truth": { visible: false },
          },
        },
        "Plot!dias": { title: "WRMSE", showLegend: true, isSynced: true, xAxisVal: "timestamp",
                       paths: [{ value: "/metrics.wrmse", enabled: true, timestampMethod: "receiveTime" }] },
        "RosOut!dias": { searchTerms: [], minLogLevel: 1, topicToRender: "/log" },
      },
      globalVariables: {}, userNodes: {}, playbackConfig: { speed: 1 },
      layout: { direction: "row", first: "3D!dias", splitPercentage: 62,
                second: { direction: "column", first: "Plot!dias", second: "RosOut!dias",
                          splitPercentage: 45 } },
    },
  },
  working: undefined,
  syncInfo: undefined,
};
