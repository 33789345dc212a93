// Entry point: hash routes (#/ and #/device/ID) so any static server can serve the page, focus
// moved to the new page's heading on navigation, and a performance mark when the first page has
// rendered its data (the e2e test reads it as the first-render time).
import { renderDevice } from './views/device';
import { renderOverview } from './views/overview';
import './styles.css';

const root = document.getElementById('main') as HTMLElement;
let firstRender = true;

async function route(): Promise<void> {
  const match = location.hash.match(/^#\/device\/(.+)$/);
  const id = match ? decodeURIComponent(match[1]) : null;
  document.title = id ? `${id} · magcald` : 'Devices · magcald';
  const page = id ? renderDevice(root, id) : renderOverview(root);
  if (!firstRender) root.querySelector<HTMLElement>('h1')?.focus();
  await page;
  if (firstRender) {
    firstRender = false;
    performance.mark('magcal:first-render');
    document.body.dataset.rendered = 'true';
  }
}

window.addEventListener('hashchange', () => void route());
void route();
