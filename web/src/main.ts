// Entry point: hash routes (#/ and #/device/ID) so any static server can serve the page, focus
// moved to the new page's heading on navigation, and a performance mark when the first page has
// rendered its data (the e2e test reads it as the first-render time).
import { getToken, setToken } from './api';
import { h } from './dom';
import { renderDevice } from './views/device';
import { renderOverview } from './views/overview';
import './styles.css';

const root = document.getElementById('main') as HTMLElement;
let firstRender = true;

async function route(): Promise<void> {
  const match = location.hash.match(/^#\/device\/(.+)$/);
  const id = match ? decodeURIComponent(match[1]) : null;
  document.title = id ? `${id} · magcald` : 'Overview · magcald';
  const page = id ? renderDevice(root, id) : renderOverview(root);
  if (!firstRender) root.querySelector<HTMLElement>('h1')?.focus();
  await page;
  if (firstRender) {
    firstRender = false;
    performance.mark('magcal:first-render');
    document.body.dataset.rendered = 'true';
  }
}

// Access token dialog: opened from the header button or from a 401/403 error box.
function tokenDialog(): HTMLDialogElement {
  const input = h('input', { id: 'token-input', type: 'password', autocomplete: 'off', spellcheck: 'false',
    'aria-describedby': 'token-hint' });
  const dialog = h('dialog', { class: 'token-dialog', 'aria-labelledby': 'token-title' },
    h('form', { method: 'dialog' },
      h('h2', { id: 'token-title' }, 'Access token'),
      h('div', { class: 'field' }, h('label', { for: 'token-input' }, 'Bearer token'), input,
        h('small', { id: 'token-hint', class: 'muted' },
          'Needed only when magcald runs with --tokens: read to look, write to upload. Kept for this tab only.')),
      h('div', { class: 'actions' },
        h('button', { type: 'submit', class: 'primary', value: 'save' }, 'Save'),
        h('button', { type: 'submit', value: 'clear' }, 'Clear'),
        h('button', { type: 'submit', value: 'cancel' }, 'Cancel'))));
  dialog.addEventListener('close', () => {
    if (dialog.returnValue === 'save') setToken(input.value.trim());
    if (dialog.returnValue === 'clear') setToken('');
    if (dialog.returnValue === 'save' || dialog.returnValue === 'clear') void route();
  });
  document.body.appendChild(dialog);
  const open = () => { input.value = getToken(); dialog.showModal(); input.focus(); };
  document.getElementById('token-button')?.addEventListener('click', open);
  document.addEventListener('magcal:token', open);
  return dialog;
}

// The skip link must not change the hash (that is the router's): it only moves focus.
document.querySelector('a.skip')?.addEventListener('click', (event) => {
  event.preventDefault();
  root.focus();
});

tokenDialog();
// Only '#/…' hashes are routes; anything else (an in-page anchor) leaves the page as it is.
window.addEventListener('hashchange', () => {
  if (location.hash === '' || location.hash.startsWith('#/')) void route();
});
void route();
