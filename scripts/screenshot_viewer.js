// Screenshot of a recording in rerun's web viewer, for the README (docs/recording.png).
// Needs Debian's chromium and `npm install playwright-core`; rerun's web viewer must be serving:
//   apf-robot run key_door --trials 60 --record shot.rrd
//   rerun --serve-web --web-viewer-port 9090 --port 9877 shot.rrd &
//   node scripts/screenshot_viewer.js \
//     "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A9877%2Fproxy&renderer=webgl" \
//     docs/recording.png 30000
// Software WebGL (SwiftShader) stands in for a GPU; the wait lets the viewer load and stream.
const { chromium } = require('playwright-core');

(async () => {
  const [url, out, waitMs] = process.argv.slice(2);
  const browser = await chromium.launch({
    executablePath: '/usr/bin/chromium', headless: true,
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
      '--ignore-gpu-blocklist', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  const page = await browser.newPage({ viewport: { width: 1600, height: 1000 } });
  await page.goto(url, { waitUntil: 'load' });
  await page.waitForTimeout(Number(waitMs || 30000));
  await page.screenshot({ path: out });
  await browser.close();
})();
