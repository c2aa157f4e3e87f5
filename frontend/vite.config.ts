import preact from "@preact/preset-vite";
import { defineConfig } from "vitest/config";

// `npm run dev` proxies the API, the live socket and the 3D view to a running `hils serve`
const target = process.env.HILS_DEV_TARGET ?? "http://127.0.0.1:8000";

export default defineConfig({
  plugins: [preact()],
  build: {
    outDir: "dist",
    emptyOutDir: true,
    target: "es2022",
    sourcemap: false,
    chunkSizeWarningLimit: 400,
  },
  server: {
    proxy: {
      "/api": { target, ws: true },
      "/viser": { target, ws: true },
      "/metrics": { target },
    },
  },
  test: {
    environment: "node",
    include: ["test/**/*.test.ts"],
  },
});
